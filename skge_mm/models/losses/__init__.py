"""Task losses of the driving model."""
from .bce_dice_loss import BCEDiceLoss
from .driving_l1_loss import DrivingL1Loss
from .mgn import MGNBalancer

__all__ = ['BCEDiceLoss', 'DrivingL1Loss', 'MGNBalancer']
