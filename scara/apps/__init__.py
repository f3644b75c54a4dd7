"""Applications: the study, the Monte-Carlo campaign and the identification, with their
configuration, output folders and provenance.

Imports every layer below; only the command line (:mod:`scara.cli`) imports them.
"""
