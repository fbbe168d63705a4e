"""Pictures (PNG) and an offline ``report.html`` with a fold viewer of a run folder."""

from fabkit.report.html import load_run, write_report
from fabkit.report.pictures import render_pictures, render_solids
from fabkit.report.viewer import viewer_data

__all__ = ["load_run", "render_pictures", "render_solids", "viewer_data", "write_report"]
