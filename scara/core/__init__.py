"""Foundation: errors, input checks, files written atomically and never through a link, the
list of a result's files, numbers for people, the compiled numerics the hot loops share.

Imports nothing of the package above it.
"""
