# OpenMMLab model index (mim): the models of this repository, with their
# configs, results and, where the authors released a checkpoint, its Weights.
Import:
- configs/skge/metafile.yaml
