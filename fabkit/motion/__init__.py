"""Motion planning of the unfolding: from the printed stack to the shape (issue 10).

:func:`plan_unfolding` (planner.py) finds the hinge order and angles over time; :class:`Plan`
(plan.py) is what ``unfold.json`` holds; tree.py is the rigid tree kinematics of the format;
collide.py the moving-versus-static collision tests.
"""

from fabkit.motion.plan import Blocker, Plan, PlanHinge, PlanStep
from fabkit.motion.planner import MotionBlocked, plan_unfolding

__all__ = ["Blocker", "MotionBlocked", "Plan", "PlanHinge", "PlanStep", "plan_unfolding"]
