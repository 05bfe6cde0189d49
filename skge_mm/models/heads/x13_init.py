"""x13's weight initialisation, shared by its heads."""
from torch import nn


def kaiming_normal_weights(module: nn.Module) -> nn.Module:
    """Kaiming-normal (fan-in, ReLU gain) on every Conv2d / Linear weight.

    Biases keep PyTorch's default init, as in x13's ``kaiming_init``
    (docs/models.md#architecture); mmengine's ``kaiming_init`` would also
    zero them.
    """
    for m in module.modules():
        if isinstance(m, (nn.Conv2d, nn.Linear)):
            nn.init.kaiming_normal_(m.weight, nonlinearity='relu')
    return module
