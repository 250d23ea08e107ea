"""The one exception flatland raises for bad input.

Every check on user input (a scene file, a scene built in Python, command-line
settings) raises :class:`SceneError` with a message that names the place (the TOML
key, the shape index, the material name) and the problem.  Nothing invalid is
allowed to reach a numba kernel, where it would surface as a traceback or a NaN.
"""


class SceneError(ValueError):
    """Invalid scene or render settings; the message names the place and the problem."""

    def __init__(self, where: str, problem: str):
        self.where = where
        self.problem = problem
        super().__init__(f"{where}: {problem}" if where else problem)
