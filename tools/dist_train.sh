#!/usr/bin/env bash
# Train with N processes on this machine: torchrun starts N copies of
# tools/train.py with mmengine's pytorch launcher (as mmsegmentation's
# tools/dist_train.sh does); each process takes 1/N of every epoch.
#
#   [PORT=29500] [DIST_BACKEND=nccl|gloo] \
#       bash tools/dist_train.sh CONFIG N [tools/train.py options]
#
# Environment:
#   PORT          rendezvous port (default 29500; pick a free one per job)
#   NNODES, NODE_RANK, MASTER_ADDR   multi-node runs (default 1, 0, 127.0.0.1)
#   DIST_BACKEND  torch.distributed backend; default nccl when torch sees a
#                 GPU, else gloo (the configs say nccl, which needs GPUs).
#                 Passed as --cfg-options env_cfg.dist_cfg.backend=...;
#                 a later --cfg-options of yours wins.
#   PYTHON        interpreter (default python)
#
# Without a GPU, mmengine 0.10.7's launcher still calls
# torch.cuda.set_device(LOCAL_RANK) and its DDP wrapper passes
# device_ids=[LOCAL_RANK], both of which fail on CPU. So on CPU each process
# opens the process group itself before tools/train.py runs (the Runner then
# skips its own init_dist; dist_cfg's other keys are not used) and the model
# wrapper (mmengine's MMDistributedDataParallel unless the config sets
# model_wrapper_cfg; MGN needs no wrapper of its own) gets device_ids=None.
set -euo pipefail

if [ $# -lt 2 ]; then
    echo "usage: $0 CONFIG N [tools/train.py options]" >&2
    exit 2
fi
CONFIG=$1
NPROC=$2
shift 2
NNODES=${NNODES:-1}
NODE_RANK=${NODE_RANK:-0}
PORT=${PORT:-29500}
MASTER_ADDR=${MASTER_ADDR:-127.0.0.1}
PYTHON=${PYTHON:-python}
TOOLS=$(cd "$(dirname "$0")" && pwd)

if "$PYTHON" -c 'import sys, torch; sys.exit(not torch.cuda.is_available())'
then
    HAS_GPU=1
else
    HAS_GPU=0
fi
if [ -z "${DIST_BACKEND:-}" ]; then
    if [ "$HAS_GPU" = 1 ]; then DIST_BACKEND=nccl; else DIST_BACKEND=gloo; fi
fi

TORCHRUN=(torchrun --nnodes="$NNODES" --node_rank="$NODE_RANK"
          --master_addr="$MASTER_ADDR" --master_port="$PORT"
          --nproc_per_node="$NPROC")
TRAIN_ARGS=("$CONFIG" --launcher pytorch
            --cfg-options "env_cfg.dist_cfg.backend=$DIST_BACKEND")
if [ "$HAS_GPU" = 1 ]; then
    exec "${TORCHRUN[@]}" "$TOOLS/train.py" "${TRAIN_ARGS[@]}" "$@"
fi
# CPU: open the process group, then run tools/train.py as __main__
CPU_BOOTSTRAP="
import runpy, sys
import torch.distributed as dist
dist.init_process_group(backend='$DIST_BACKEND')
sys.argv = sys.argv[1:]
runpy.run_path(sys.argv[0], run_name='__main__')
"
exec "${TORCHRUN[@]}" --no-python "$PYTHON" -c "$CPU_BOOTSTRAP" \
    "$TOOLS/train.py" "${TRAIN_ARGS[@]}" model_wrapper_cfg.device_ids=None "$@"
