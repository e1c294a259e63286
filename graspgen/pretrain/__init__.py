"""graspgen.pretrain"""
