"""Control: everything one control step uses, in plain numpy (no ROS, no bags, no plant).

Modules, one concept each (the paper's equations are cited in each):

- :mod:`~tde_control.control.trajectory`: the reference ``q_d(t)`` and its derivatives;
- :mod:`~tde_control.control.differentiator`: acceleration estimators for the TDE (backward
  difference, the paper's SOED, the simulator's oracle) and their registry ``ACCEL_SOURCES``;
- :mod:`~tde_control.control.tde`: time delay estimation (eqs. 29, 31) and its stability bound;
- :mod:`~tde_control.control.fractional`: Grünwald-Letnikov differintegrals, full and bounded
  memory;
- :mod:`~tde_control.control.laws`: one module per law (FOTSMC-PID, FOTSMC, AFONTSMC, PD) and the
  registry ``LAWS``; ``laws.base`` holds the step protocol and the TDE front end;
- :mod:`~tde_control.control.parameters`: the parameter schemas and ``config/controllers.yaml``;
- :mod:`~tde_control.control.registry`: building an object by name, with one error format;
- :mod:`~tde_control.control.history`: the ring of past errors that seeds a law switched in.

The same law object runs in ``tde sim``, in the controller node and in offline replay. This
package imports nothing from ``bags``, ``analysis``, ``experiments`` or ``nodes``, and no ROS
package (test/test_architecture.py). Import the modules directly, e.g.
``from tde_control.control.laws import make_law``.
"""
