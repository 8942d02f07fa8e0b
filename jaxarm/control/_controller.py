"""The controller interface: a controller that owns its part of the loop state.

A closed loop holds the plant's states and the controller's side by side and integrates
them together: the controller says what its states are (`init`), what it commands
(`output`) and how its states move (`rates`), all at one instant of the loop and from the
same measurement and reference, so that the solver's stages see one consistent
continuous-time system. The controller object itself is static (hashable: a frozen
dataclass of settings, a static argument of `jit`); its `params` (gains, limits) are a
pytree of arrays, traced: vmap them over variants and differentiate through them. Its
state is a pytree too, typically a NamedTuple.

A loop (`jaxarm.sim`'s, for the station keeper) calls, at every evaluation of its vector field,

    command = controller.output(params, state, measurement, reference, t)
    d_state = controller.rates(params, state, measurement, reference, t)

and integrates d_state with the plant's derivative by the same solver step. Both take the
same arguments so that a controller computes its error once and JAX's common-subexpression
elimination shares it. A controller may offer the two at once: the fixed-base and the
arm-on-vehicle loops call `SlidingModeArm.step`, whose command and rates come from one
surface and one evaluation of its model.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable


@runtime_checkable
class Controller(Protocol):
    """What a closed loop needs of a controller.

    Methods:
        check(params, batched=False): raises a one-line ValueError for bad params (wrong
            shapes always; negative or non-finite values where they are concrete), before
            anything is traced; `batched`: the leaves carry a leading batch axis.
        init(params, measurement, reference) -> state: the controller's state at the
            start of a run (a pytree, its leaves the arrays the loop integrates).
        output(params, state, measurement, reference, t) -> command: what it sends to the
            plant (an actuator's input: a wrench, torques).
        rates(params, state, measurement, reference, t) -> d state / dt: a pytree like
            `state`.
    """

    def check(self, params: Any, batched: bool = False) -> None: ...

    def init(self, params: Any, measurement: Any, reference: Any) -> Any: ...

    def output(self, params: Any, state: Any, measurement: Any, reference: Any, t) -> Any: ...

    def rates(self, params: Any, state: Any, measurement: Any, reference: Any, t) -> Any: ...
