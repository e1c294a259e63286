"""graspgen.data"""
