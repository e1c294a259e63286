"""graspgen.stages"""
