"""The specimen's names that a command line offers as choices, kept apart from the models so that
building a parser imports neither numba nor the kernels (issue 11: start-up).  The modules that
own each name re-export it: ``drivers.TESTS``, ``contact.TANGENTIAL_LAWS``."""

#: the loading tests of :mod:`.drivers`
TESTS = ("triaxial", "one-dimensional", "proportional")
#: the tangential contact laws of :mod:`.contact`
TANGENTIAL_LAWS = ("mindlin-deresiewicz", "no-slip")
