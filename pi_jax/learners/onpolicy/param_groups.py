"""The parameter groups of a summed policy and its value network, by which updates are logged
(pi_jax.learners.onpolicy.diagnostics) and the recurrent branch gets its own step size (PPO).

A params tree is {"policy": flax params, "log_std": [action_size], "value": flax params}. Its
GROUPS: the policy's branches (`linear`; `nonlinear`, which is also MLP's one branch and SCN's
nonlinear one; `lstm`, the recurrent branch with its head), the `value` network and `log_std`.
"""

from __future__ import annotations

import jax

GROUPS = ("linear", "nonlinear", "lstm", "value", "log_std")
BRANCH_GROUPS = {
    "linear": "linear",
    "nonlinear": "nonlinear",
    "mlp": "nonlinear",
    "scn_nonlinear": "nonlinear",
    "lstm": "lstm",
}
"""The group of each policy branch (pi_jax.models.networks.BranchPolicy's names)."""
BRANCH_PREFIX = "branch_modules_"
"""How flax names a BranchPolicy's branch in its parameters."""


def branch_group(module: str) -> str:
    """The group of the policy's top-level flax module `module` (e.g. "branch_modules_lstm")."""
    return BRANCH_GROUPS[module.removeprefix(BRANCH_PREFIX)]


def split_groups(tree: dict) -> dict[str, list]:
    """{group: [subtrees]} of a tree shaped like the params (gradients, changes, the params)."""
    parts: dict[str, list] = {group: [] for group in GROUPS}
    for module, subtree in tree["policy"]["params"].items():
        parts[branch_group(module)].append(subtree)
    parts["value"].append(tree["value"])
    parts["log_std"].append(tree["log_std"])
    return parts


def group_mask(params: dict, group: str) -> dict:
    """A tree of bools shaped like `params`: True on the leaves of `group` (for optax.masked)."""
    return {
        "policy": {
            "params": {
                module: _fill(subtree, branch_group(module) == group)
                for module, subtree in params["policy"]["params"].items()
            }
        },
        "log_std": group == "log_std",
        "value": _fill(params["value"], group == "value"),
    }


def _fill(tree, value: bool):
    return jax.tree.map(lambda _: value, tree)
