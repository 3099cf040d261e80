"""Closed-loop simulation on the full nonlinear robot: whether the simplified controller still tracks.

``rigid`` (the robot's dynamics compiled with numba: ABA, RNEA, tool position), ``reference``
(the motion on the controller's clock), ``loop`` (the compiled loop: sampled controller,
hold, delay, saturation, friction, Runge-Kutta), ``closed_loop`` (one run: plant, controller,
reference, feedforward), ``study`` (the five simplified models in closed loop and the
recommendation), ``python_loop`` (the same loop over ``pin.aba`` in plain Python: the tests'
independent route and the benchmark's reference). See docs/simulation.md.
"""
