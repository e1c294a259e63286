"""graspgen.nn"""
