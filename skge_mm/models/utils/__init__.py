"""Model utilities: Swin weight conversion between timm and mmseg, the
authors' checkpoints, and ImageNet weights through the libraries' caches."""
from .checkpoint_convert import (AUTHORS_FORMATS, CheckpointConversionError,
                                 authors_to_skge, skge_to_authors,
                                 unwrap_state_dict, zero_unused_skgeswin)
from .pretrained_download import (PretrainedUnavailableError,
                                  load_timm_state_dict, load_url_state_dict,
                                  torch_hub_cache_file)
from .swin_convert import (find_swin_roots, swin_mmseg_to_timm,
                           swin_official_to_timm, swin_timm_to_mmseg)

__all__ = ['AUTHORS_FORMATS', 'CheckpointConversionError',
           'PretrainedUnavailableError', 'authors_to_skge', 'find_swin_roots',
           'load_timm_state_dict', 'load_url_state_dict', 'skge_to_authors',
           'swin_mmseg_to_timm', 'swin_official_to_timm',
           'swin_timm_to_mmseg', 'torch_hub_cache_file', 'unwrap_state_dict',
           'zero_unused_skgeswin']
