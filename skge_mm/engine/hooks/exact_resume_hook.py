"""Hook that makes ``--resume`` continue exactly where the run stopped."""
import copy
import random
from functools import partial
from typing import Any, Dict, List, Optional

import numpy as np
import torch
from mmengine.dataset.utils import worker_init_fn as mmengine_worker_init_fn
from mmengine.dist import get_rank, get_world_size
from mmengine.hooks import CheckpointHook, EarlyStoppingHook, Hook
from mmengine.model import is_model_wrapper
from mmengine.runner import EpochBasedTrainLoop
from mmseg.registry import HOOKS
from torch.utils.data import BatchSampler, DataLoader

from skge_mm.models.losses.mgn import MGNBalancer
from skge_mm.utils.safe_checkpoint_load import from_plain, to_plain
from ..rng_state import (SkipFirstSampler, capture_rng_state, derive_seed,
                         epoch_generator, restore_rng_state, sampler_state,
                         seed_worker)
from .nonfinite_guard_hook import NonFiniteGuardHook

#: top-level checkpoint key of the state this hook saves
RESUME_STATE_KEY = 'resume_state'
#: version of that state's layout
RESUME_STATE_VERSION = 1
#: the "epoch" key of the validation loader's generator (any epoch's is
#: smaller)
VAL_STREAM = 2**31 - 1
#: counters of hooks whose state mmengine does not checkpoint
_HOOK_STATE = ((EarlyStoppingHook, ('wait_count', 'best_score')),
               (NonFiniteGuardHook, ('skipped_steps', 'consecutive_skips')))


def _bare_model(runner) -> torch.nn.Module:
    model = runner.model
    return model.module if is_model_wrapper(model) else model


def _epoch_length(loop) -> int:
    """Iterations per epoch of an epoch-based loop (its full length)."""
    return loop.max_iters // max(loop.max_epochs, 1)


def _schedulers(runner) -> list:
    """The runner's built parameter schedulers, flattened (may be [])."""
    schedulers = runner.param_schedulers
    if isinstance(schedulers, dict):
        schedulers = [s for group in schedulers.values() for s in group]
    return [s for s in schedulers or [] if hasattr(s, 'state_dict')]


def _scheduler_states(runner) -> Any:
    """Copies of the schedulers' states, laid out as in a checkpoint."""
    schedulers = runner.param_schedulers
    if isinstance(schedulers, dict):
        return {name: [copy.deepcopy(s.state_dict()) for s in group]
                for name, group in schedulers.items()}
    return [copy.deepcopy(s.state_dict()) for s in schedulers or []]


def _param_groups(runner) -> Optional[List[dict]]:
    """The optimizer's hyper-parameters per group (``params`` left out)."""
    optimizer = getattr(runner.optim_wrapper, 'optimizer', None)
    if optimizer is None:  # OptimWrapperDict: several optimizers
        return None
    return [{k: copy.deepcopy(v) for k, v in group.items() if k != 'params'}
            for group in optimizer.param_groups]


@HOOKS.register_module()
class ExactResumeHook(Hook):
    """Checkpoint what mmengine does not, so a resumed run draws the same.

    With it, ``--resume`` continues an ``EpochBasedTrainLoop`` training
    bit-identically on CPU (same machine, same thread count;
    docs/training.md#resume):

    * **saving** (``before_save_checkpoint``): the checkpoint gets a
      ``resume_state`` entry, plain data that loads with
      ``weights_only=True``: torch's CPU and CUDA generator states, numpy's
      and Python's random states (:mod:`skge_mm.engine.rng_state`), the
      training sampler's ``seed`` / ``epoch``, the MGN balancers'
      first-batch losses and weight sum, and the counters of
      ``EarlyStoppingHook`` and ``NonFiniteGuardHook``. An epoch checkpoint
      always describes the end of its training epoch, before that epoch's
      validation: mmengine writes it again after the validation when the
      best score improved, and then ``resume_state`` also holds the
      message hub, the schedulers and the learning rates of before the
      validation (``pre_validation``);
    * **resuming** (``after_load_checkpoint`` with ``resume=True``, and
      again at ``before_train``): all of it is restored, the schedulers'
      ``begin`` / ``end`` are those of this run's config (a run stopped
      after ``max_epochs=k`` saved ``end=k``), and the validation of the
      checkpoint's epoch is run again (``rerun_validation``), so the plateau
      scheduler, early stopping, the best checkpoint and the random streams
      go on as in the uninterrupted run;
    * **validation**: its dataloader gets a generator of its own (seeded
      from ``(seed, VAL_STREAM, rank)``), so making its iterator draws
      nothing from the global generator;
    * **every epoch** (``before_train_epoch``): the training dataloader's
      ``generator`` is seeded from ``(seed, epoch, rank)``, so its base seed
      (and each worker's, ``base_seed + worker``) does not depend on the
      global generator; mmengine's default ``worker_init_fn`` is replaced by
      :func:`~skge_mm.engine.rng_state.seed_worker`;
    * **mid-epoch** (an iteration checkpoint, ``by_epoch=False``): the
      resumed epoch leaves out the samples of the batches already trained
      (:class:`~skge_mm.engine.rng_state.SkipFirstSampler`) and goes on at
      the next one.

    A checkpoint without ``resume_state`` (written without this hook) still
    resumes, with a warning that the continuation is not exact. It is in
    ``default_hooks`` of ``configs/_base_/default_runtime.py``.

    Args:
        rerun_validation: repeat the validation of the checkpoint's epoch
            when resuming from an epoch checkpoint (needed for an exact
            continuation whenever validation steers the run).
    """

    priority = 'LOWEST'  # after every hook's before_train / before_epoch

    def __init__(self, rerun_validation: bool = True) -> None:
        self.rerun_validation = rerun_validation
        self._loaded: Optional[Dict[str, Any]] = None
        self._skipping: Optional[SkipFirstSampler] = None
        self._pre_val: Optional[Dict[str, Any]] = None
        self._spans: List[tuple] = []

    # ------------------------------------------------------------------
    # what is saved
    # ------------------------------------------------------------------
    def _core_state(self, runner, stage: Optional[str],
                    epoch_end: bool) -> Dict[str, Any]:
        """The live random streams, sampler, MGN and hook counters."""
        loader = runner.train_loop.dataloader
        return dict(
            version=RESUME_STATE_VERSION,
            rank=get_rank(),
            world_size=get_world_size(),
            stage=stage,
            epoch_end=bool(epoch_end),
            rng=capture_rng_state(),
            sampler=sampler_state(getattr(loader, 'sampler', None)),
            mgn=self._balancer_states(runner),
            hooks=self._hook_states(runner))

    @staticmethod
    def _balancer_states(runner) -> Dict[str, dict]:
        states = {}
        for name, module in _bare_model(runner).named_modules():
            balancer = getattr(module, 'loss_balancer', None)
            if isinstance(balancer, MGNBalancer):
                losses = balancer.initial_losses
                states[name] = dict(
                    initial_sum=balancer.initial_sum,
                    initial_losses=None if losses is None else
                    losses.detach().cpu().clone())
        return states

    @staticmethod
    def _hook_states(runner) -> List[list]:
        states = []
        for hook in runner.hooks:
            for cls, attrs in _HOOK_STATE:
                if isinstance(hook, cls):
                    states.append([type(hook).__name__,
                                   {a: getattr(hook, a) for a in attrs}])
        return states

    def _snapshot(self, runner, epoch: int) -> Optional[Dict[str, Any]]:
        """The state at the end of training epoch ``epoch`` (1-based).

        None when no checkpoint hook saves a best checkpoint: only that
        writes an epoch checkpoint again after the validation.
        """
        if not any(isinstance(h, CheckpointHook) and getattr(
                h, 'save_best', None) for h in runner.hooks):
            return None
        return dict(epoch=epoch, iter=runner.iter,
                    core=self._core_state(runner, 'train', True),
                    message_hub=runner.message_hub.state_dict(),
                    param_schedulers=_scheduler_states(runner),
                    param_groups=_param_groups(runner))

    def before_save_checkpoint(self, runner, checkpoint: dict) -> None:
        """Add ``checkpoint['resume_state']`` (plain data)."""
        meta = checkpoint.get('meta', {})
        stage = runner.message_hub.get_info('loop_stage')
        loop = runner.train_loop
        snap = self._pre_val
        if (stage == 'val' and snap is not None
                and meta.get('epoch') == snap['epoch']
                and meta.get('iter') == snap['iter']):
            # mmengine re-saves the epoch checkpoint after a better
            # validation: keep describing the end of the training epoch
            state = dict(snap['core'], pre_validation=dict(
                message_hub=snap['message_hub'],
                param_schedulers=snap['param_schedulers'],
                param_groups=snap['param_groups']))
        else:
            epoch_end = False
            if isinstance(loop, EpochBasedTrainLoop) and stage == 'train':
                epoch_end = meta.get('iter') == meta.get('epoch', -1) * \
                    _epoch_length(loop)
            state = self._core_state(runner, stage, epoch_end)
        checkpoint[RESUME_STATE_KEY] = to_plain(state, RESUME_STATE_KEY)

    # ------------------------------------------------------------------
    # resuming
    # ------------------------------------------------------------------
    def before_run(self, runner) -> None:
        """Remember the schedulers' spans of this run's config."""
        self._spans = [(s, getattr(s, 'begin', None), getattr(s, 'end', None))
                       for s in _schedulers(runner)]

    def after_load_checkpoint(self, runner, checkpoint: dict) -> None:
        """Restore the saved state when resuming (not for ``load_from``)."""
        if not getattr(runner, '_resume', False):
            return
        state = checkpoint.get(RESUME_STATE_KEY)
        if not isinstance(state, dict) or state.get('version') != \
                RESUME_STATE_VERSION:
            runner.logger.warning(
                f'the checkpoint has no {RESUME_STATE_KEY!r} (written '
                'without ExactResumeHook): training resumes, but the random '
                'streams start afresh, so it does not continue exactly '
                '(docs/training.md#resume)')
            self._loaded = None
            return
        pre_val = state.get('pre_validation')
        if pre_val:
            self._use_pre_validation(runner, checkpoint, from_plain(pre_val))
        self._restore_rng(runner, state, log=True)
        self._restore_sampler(runner, state.get('sampler') or {})
        self._restore_balancers(runner, state.get('mgn') or {})
        self._restore_hooks(runner, state.get('hooks') or [])
        self._loaded = state

    @staticmethod
    def _use_pre_validation(runner, checkpoint: dict, pre_val: dict) -> None:
        """Give mmengine the state of before the epoch's validation."""
        checkpoint['message_hub'] = pre_val['message_hub']
        if 'param_schedulers' in checkpoint:
            checkpoint['param_schedulers'] = pre_val['param_schedulers']
        groups = (checkpoint.get('optimizer') or {}).get('param_groups')
        saved = pre_val.get('param_groups')
        if groups is not None and saved is not None and \
                len(groups) == len(saved):
            for group, hyper in zip(groups, saved):
                group.update(hyper)
        elif 'optimizer' in checkpoint:
            runner.logger.warning(
                'the learning rates of before the checkpoint epoch\'s '
                'validation could not be restored (several optimizers); '
                'the run does not continue exactly')

    @staticmethod
    def _restore_rng(runner, state: dict, log: bool = False) -> None:
        rank, world = get_rank(), get_world_size()
        diff_rank_seed = bool(
            getattr(runner, '_randomness_cfg', {}).get('diff_rank_seed'))
        if rank != state.get('rank', 0) and diff_rank_seed:
            # only rank 0 writes checkpoints: other ranks' streams are gone
            seed = derive_seed(runner.seed % 2**32, runner.iter, rank)
            random.seed(seed)
            np.random.seed(seed)
            torch.manual_seed(seed)
            if log:
                runner.logger.warning(
                    f'rank {rank}: the checkpoint holds rank 0\'s random '
                    'state only (diff_rank_seed=True), so this rank is '
                    'reseeded; the continuation is not bit-identical')
            return
        if log and world != state.get('world_size', 1):
            runner.logger.warning(
                f'the checkpoint was written by {state.get("world_size")} '
                f'process(es), this run has {world}: the data split differs, '
                'so it does not continue exactly')
        notes = restore_rng_state(state['rng'])
        for note in notes if log else ():
            runner.logger.warning(note)

    @staticmethod
    def _restore_sampler(runner, saved: dict) -> None:
        sampler = getattr(runner.train_loop.dataloader, 'sampler', None)
        while isinstance(sampler, SkipFirstSampler):
            sampler = sampler.sampler
        seed = saved.get('seed')
        if seed is not None and isinstance(getattr(sampler, 'seed', None),
                                           int) and sampler.seed != seed:
            runner.logger.warning(
                f'train sampler: seed {sampler.seed} of this config, '
                f'{seed} in the checkpoint; using the checkpoint\'s')
            sampler.seed = seed

    @staticmethod
    def _restore_balancers(runner, saved: Dict[str, dict]) -> None:
        modules = dict(_bare_model(runner).named_modules())
        for name, state in saved.items():
            balancer = getattr(modules.get(name), 'loss_balancer', None)
            if not isinstance(balancer, MGNBalancer):
                runner.logger.warning(
                    f'the checkpoint holds MGN state for {name or "model"!r}'
                    ', which this model does not have; ignored')
                continue
            if state.get('initial_sum') is not None:
                balancer.initial_sum = float(state['initial_sum'])
            if state.get('initial_losses') is not None:
                balancer.initial_losses = torch.as_tensor(
                    state['initial_losses'])

    @staticmethod
    def _restore_hooks(runner, saved: List[list]) -> None:
        pending = [list(entry) for entry in saved]
        for hook in runner.hooks:
            for index, (name, attrs) in enumerate(pending):
                if type(hook).__name__ == name:
                    for key, value in attrs.items():
                        setattr(hook, key, value)
                    pending.pop(index)
                    break

    def _restore_spans(self, runner) -> None:
        """Schedulers' begin / end as this run's config has them."""
        for scheduler, begin, end in self._spans:
            if (scheduler.begin, scheduler.end) != (begin, end):
                runner.logger.info(
                    f'{type(scheduler).__name__}: begin/end {begin}/{end} '
                    'of this config (the checkpoint\'s run had '
                    f'{scheduler.begin}/{scheduler.end})')
                scheduler.begin, scheduler.end = begin, end

    # ------------------------------------------------------------------
    # training
    # ------------------------------------------------------------------
    def before_train(self, runner) -> None:
        """Seed the workers; finish a resume (random state, validation)."""
        loader = runner.train_loop.dataloader
        if isinstance(loader, DataLoader) and loader.num_workers > 0:
            init_fn = loader.worker_init_fn
            if isinstance(init_fn, partial) and \
                    init_fn.func is mmengine_worker_init_fn:
                loader.worker_init_fn = partial(
                    seed_worker,
                    disable_subprocess_warning=init_fn.keywords.get(
                        'disable_subprocess_warning', False))
            elif init_fn is None:
                loader.worker_init_fn = seed_worker
        self._seed_eval_loader(runner)
        state, self._loaded = self._loaded, None
        if state is None:
            return
        self._restore_spans(runner)
        self._restore_rng(runner, state)  # anything drawn since the load
        loop = runner.train_loop
        if state.get('epoch_end') and isinstance(loop, EpochBasedTrainLoop):
            self._pre_val = self._snapshot(runner, runner.epoch)
            if self.rerun_validation:
                self._repeat_validation(runner)

    @staticmethod
    def _seed_eval_loader(runner) -> None:
        """Give the validation loader its own generator.

        Without one, torch draws the loader's base seed from the global
        generator whenever an iterator is made: with persistent workers only
        at the first validation, which a resumed run meets at another point
        of the random stream (its repeated validation) than the
        uninterrupted run did.
        """
        loop = runner.val_loop
        loader = getattr(loop, 'dataloader', None)
        if isinstance(loader, DataLoader) and loader.generator is None:
            loader.generator = epoch_generator(runner.seed, VAL_STREAM,
                                               get_rank())

    @staticmethod
    def _repeat_validation(runner) -> None:
        """Run the validation that followed the checkpoint's epoch."""
        loop = runner.train_loop
        if (runner.val_loop is None or loop.epoch >= loop.max_epochs
                or loop.stop_training):
            return
        loop._decide_current_val_interval()
        if loop.epoch >= loop.val_begin and \
                loop.epoch % loop.val_interval == 0:
            runner.logger.info(
                f'resumed after epoch {loop.epoch}: its validation runs '
                'again (the checkpoint was written before it), so the '
                'schedulers and early stopping continue as they would have')
            runner.val_loop.run()

    def before_train_epoch(self, runner) -> None:
        """Seed the epoch's loader; skip batches an interrupted epoch did."""
        loop = runner.train_loop
        if not isinstance(loop, EpochBasedTrainLoop):
            return
        loader = loop.dataloader
        if not isinstance(loader, DataLoader):
            return
        loader.generator = epoch_generator(runner.seed, runner.epoch,
                                           get_rank())
        length = _epoch_length(loop)
        done = runner.iter - runner.epoch * length
        if done == 0:
            return
        batch_sampler = loader.batch_sampler
        if not 0 < done <= length or type(batch_sampler) is not \
                BatchSampler:
            runner.logger.warning(
                f'resumed at iteration {runner.iter} of epoch '
                f'{runner.epoch + 1} ({length} iterations per epoch): this '
                'epoch is trained from its first batch, so the run does not '
                'continue exactly')
            return
        self._skipping = SkipFirstSampler(batch_sampler.sampler,
                                          done * batch_sampler.batch_size)
        batch_sampler.sampler = self._skipping
        runner.logger.info(
            f'resuming epoch {runner.epoch + 1} at its batch {done + 1} of '
            f'{length} (the first {done} were trained before the '
            'checkpoint)')

    def after_train_epoch(self, runner) -> None:
        """Put the sampler back; remember the state before validation."""
        if self._skipping is not None:
            batch_sampler = runner.train_loop.dataloader.batch_sampler
            if batch_sampler.sampler is self._skipping:
                batch_sampler.sampler = self._skipping.sampler
            self._skipping = None
        if isinstance(runner.train_loop, EpochBasedTrainLoop):
            self._pre_val = self._snapshot(runner, runner.epoch + 1)

    def after_val(self, runner) -> None:
        """The state before this validation is no longer needed."""
        self._pre_val = None
