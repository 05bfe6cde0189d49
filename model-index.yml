# OpenMMLab model index (read by mim and mmengine's inferencer): one
# metafile per config folder, as mmsegmentation does. Installed packages
# carry it as skge_mm/.mim/model-index.yml (setup.py); docs/models.md#model-zoo.
Import:
- configs/skge/metafile.yaml
- configs/x13/metafile.yaml
