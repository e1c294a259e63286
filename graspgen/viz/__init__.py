"""graspgen.viz"""
