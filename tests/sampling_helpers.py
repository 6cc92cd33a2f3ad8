"""The tests' shorthand for the sampler: settings and request as keywords."""

import dataclasses

from vsigd.sampling.grasp_sampler import sample_grasps
from vsigd.sampling.gropt import GrOptConfig
from vsigd.sampling.langevin import LangevinConfig
from vsigd.sampling.selection import SelectionConfig
from vsigd.sampling.settings import GraspRequest, GraspSettings


def sample_with(energy_model, clouds, num, sampler=None, translation_scale=8.0, gripper_sdf=None,
                gropt=None, selection=None, critic=None, critic_guidance=0.0,
                resting_side_search=False, **request):
    """vsigd.sampling.grasp_sampler.sample_grasps for ``clouds``, the GraspSettings built from
    ``sampler``, ``selection`` (default: none, one candidate per grasp), ``gropt`` (GrOpt
    refines where a ``gripper_sdf`` is given), ``critic_guidance`` and
    ``resting_side_search``; ``request``:
    GraspRequest's other fields (seed, viewpoints, ...)."""
    gropt = dataclasses.replace(gropt or GrOptConfig(), enabled=gripper_sdf is not None)
    no_selection = SelectionConfig(oversample=1, max_oversample=None)
    settings = GraspSettings(sampler=sampler or LangevinConfig(),
                             selection=selection or no_selection, gropt=gropt,
                             critic_guidance=critic_guidance,
                             resting_side_search=resting_side_search)
    return sample_grasps(energy_model, GraspRequest(clouds, num, settings, **request),
                         translation_scale, gripper_sdf, critic)
