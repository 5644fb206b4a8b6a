"""One module per command-line verb; each provides ``register(subparsers)``.

A verb's ``register`` adds its sub-parser and sets ``func`` to a callable taking the parsed
arguments and returning the exit status. Modules import their heavy dependencies inside
the verb function, so that ``ckc-fmu --help`` stays fast.
"""

#: Verb modules, in the order ``ckc-fmu --help`` lists them.
VERB_MODULES: tuple[str, ...] = (
    "build",
    "validate",
    "run",
    "scenarios",
    "export_ssp",
    "export_fmu",
    "export_crosscheck",
    "linearize",
    "design",
    "robot_server",
    "sweep",
    "animate",
    "compare",
    "view",
    "reproduce",
)
