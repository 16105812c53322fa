"""
``sb3-gae train --physics-helper {auto,on,off}``: whether the batched robots' training env steps half of its
worlds in a helper process (:class:`sb3_gae.common.vec_env.GaeSB3VecEnv`'s ``helper_process``).

A trainer with the helper keeps two processes spinning between steps (itself, waiting for the helper's rows, and
the helper, waiting for the next step), so ``auto`` turns it on only when two cores are free for them: it claims
two CPU slots (:func:`gae_envs.helper.claim_cpu_slots`: one ``flock``-ed file per core this process may run on,
shared by every process of the user) and holds them for the whole run. Where fewer are free (another
``sb3-gae train`` with its helper on the same cores, a sweep's other worker) it leaves the helper off and says
why on stderr. ``on`` claims the slots it can get (so that an ``auto`` run beside it sees them taken) and is on
either way; ``off`` claims none.
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Iterator

__all__ = ["CHOICES", "physics_helper"]

#: the values of ``--physics-helper``
CHOICES = ("auto", "on", "off")


@contextlib.contextmanager
def physics_helper(value: str, algo: str, env_id: str, batched: bool) -> Iterator[bool]:
    """
    Resolve ``--physics-helper`` for one ``sb3-gae train`` run, holding its CPU slots until the ``with`` ends.

    ``auto`` is on for ``gae_trpo`` (whose collector runs torch on one thread beside the helper) on a GAE robot
    stepped batched (``--vec-env dummy``), on a system that runs the helper (:func:`gae_envs.helper.supported`),
    when two CPU slots are free.

    :param value: ``auto``, ``on`` or ``off``
    :param algo: the run's algorithm (rl-zoo3's ``--algo``)
    :param env_id: the run's env id
    :param batched: whether the GAE robots run batched (``--vec-env dummy``)
    :return: (yields) whether the training env uses the helper
    """
    if value not in CHOICES:
        raise ValueError(f"--physics-helper must be auto, on or off, got {value!r}")
    if value == "off":
        yield False
        return
    import gae_envs
    import gae_envs.vector
    from gae_envs.helper import claim_cpu_slots, cpu_slot_folder, supported
    from sb3_gae.zoo import ALGO_NAME

    usable = batched and env_id in gae_envs.ENV_IDS and supported()
    if value == "auto" and not (usable and algo == ALGO_NAME):
        yield False
        return
    total = gae_envs.vector.available_cores()
    slots = claim_cpu_slots(2, total=total) if usable else None
    if slots is None and value == "on" and usable:
        slots = claim_cpu_slots(1, total=total)
    if value == "auto":
        if slots is None and total < 2:
            print(f"sb3-gae train: --physics-helper auto: off, this process may run on {total} core", file=sys.stderr)
        elif slots is None:
            print(
                f"sb3-gae train: --physics-helper auto: off, no 2 of the {total} CPU slots are free (other trainers "
                f"and their helpers spin on those cores; the slots' lock files are in {cpu_slot_folder()})",
                file=sys.stderr,
            )
        else:
            print(f"sb3-gae train: --physics-helper auto: on (CPU slots {slots.indices} of {total})", file=sys.stderr)
    try:
        yield value == "on" or slots is not None
    finally:
        if slots is not None:
            slots.release()
