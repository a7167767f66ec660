"""A headless run: the navigation system over a field on the simulated robot, as fast as it runs
(``rowpilot simulate``), and its report."""
