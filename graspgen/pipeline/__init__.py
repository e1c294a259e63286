"""graspgen.pipeline"""
