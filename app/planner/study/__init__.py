"""Studies (issue 11): a base scenario planned at every point of a grid of parameter values.

:func:`parse_study` validates a request and expands its grid (every point's scenario validated,
each error named in the request); :func:`study_table` builds the table both the service and the
command line show from each point's outcome. Planning the points is the caller's: each is an
ordinary mission (``plan_mission``, or ``plan_with_curves`` when the study asks for curves).
"""
