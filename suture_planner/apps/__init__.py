"""Applications: the suture-plan CLI, the surgical console, bringup and the trial tools.

The top layer: may import everything below it (docs/architecture.md).
"""
