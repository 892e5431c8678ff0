"""The autonomous coverage exam: plan capsule poses that see the whole mucosa, tour them gated.

- :mod:`~sim.scenario.exam.lumen`: the water volume, its mucosa and the capsule's shape.
- :mod:`~sim.scenario.exam.views`: candidate poses and the faces each sees (the camera's rule).
- :mod:`~sim.scenario.exam.cover`: weighted greedy set cover, every landmark complete.
- :mod:`~sim.scenario.exam.gating`: every pose and leg sample judged by :mod:`sim.gate`.
- :mod:`~sim.scenario.exam.tour`: order, clear paths and the timeline (:class:`ExamTour`).
- :mod:`~sim.scenario.exam.planner`: the planner that puts them together.
- :mod:`~sim.scenario.exam.session`: the exam as it runs: coverage, progress, re-planning.
"""
