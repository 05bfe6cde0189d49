"""Necks registered in mmseg's MODELS."""
from .feature_fusion_neck import FUSION_CONV_WEIGHT, FeatureFusionNeck
from .stage_skip_neck import StageSkip, StageSkipNeck, resize_to

__all__ = ['FUSION_CONV_WEIGHT', 'FeatureFusionNeck', 'StageSkip',
           'StageSkipNeck', 'resize_to']
