"""The run of ``shh scene``: what a scene needs computed (:mod:`.planner`), the grids, timings and
the equal-time comparison (:mod:`.simulate`), what a run measured (:mod:`.results`) and its reports
(:mod:`.report`)."""
