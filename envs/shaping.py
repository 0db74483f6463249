"""A dense shaped reward for the Panda tasks, for the from-scratch baselines (experiments/brax_ppo.py --reward
shaped), in the way MuJoCo Playground shapes PandaPickCube: a reach term 1 - tanh(5 d) from the hand to where it
grasps the object, a goal term 1 - tanh(5 d) from the object to where it should end that counts while the hand
holds it, and the task's sparse success on top. The demos' policies never see it: pre-training and DPPO keep
the sparse reward.

    from envs import brax_env, lift, shaping
    env = brax_env.BraxEnv(lift.Lift(), low, high, reward_fn=shaping.shaped_reward(lift.Lift()))
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from envs.core import State
from envs.panda import PandaTask

REACH_WEIGHT, GOAL_WEIGHT, SUCCESS_WEIGHT = 4.0, 8.0, 10.0  # Playground's PandaPickCube: 4 (gripper-box), 8 (box-target)
HOLD_DISTANCE = 0.02  # m from the hand to the grasp point within which the hand counts as holding the object


def shaped_reward(task: PandaTask):
    """``reward(before, after) -> ()`` of ``after``'s physics (brax_env.RewardFn): the reach and goal terms
    (task.grasp_point, task.goal_position) and SUCCESS_WEIGHT times the task's own reward (1 at success)."""

    def reward(before: State, after: State) -> jax.Array:
        physics = after.physics
        to_grasp = jnp.linalg.norm(task.robot.eef_pos(physics) - task.grasp_point(physics))
        to_goal = jnp.linalg.norm(task.object_pose(physics)[0] - task.goal_position(physics))
        held = (to_grasp < HOLD_DISTANCE).astype(jnp.float32)
        return (REACH_WEIGHT * (1.0 - jnp.tanh(5.0 * to_grasp)) + GOAL_WEIGHT * held * (1.0 - jnp.tanh(5.0 * to_goal))
                + SUCCESS_WEIGHT * after.reward)

    return reward
