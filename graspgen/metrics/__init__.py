"""graspgen.metrics"""
