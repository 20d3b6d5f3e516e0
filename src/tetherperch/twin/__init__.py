"""The MuJoCo twin: drone, rope, weight and branch, and the whole perching mission (DESIGN.md).

Read it in this order (docs/twin.md):

- ``model``: the MjSpec model from the Scenario, and laying the rope on given points;
- ``sim``: one running twin (:class:`~tetherperch.twin.sim.TwinSim`): steps, the drone's
  state, contact events;
- ``control``: the SE(3) controller the drone flies with;
- ``rope``: measures of the rope on the branch, pure functions of points;
- ``phases``: approach, wrap, the way round, flip, hang, each returning a typed result;
- ``recorder``, ``outcome``: what a run keeps, and how it ends;
- ``mission``, ``perch``: the whole mission, and the flip and hang from a wrapped start;
- ``batch``: one parallel map over seeds; ``studies``: the convergence checks.

Needs the optional extra ``twin`` (``pip install tetherperch[twin]``); ``import tetherperch``
does not import mujoco, only these modules do, when a model is built.
"""
