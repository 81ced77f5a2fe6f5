"""Small helpers with no knowledge of robots: atomic file writes.

======================  =====================================================================
module                  contents
======================  =====================================================================
``util.atomic``         write a file (or fill a path) so that readers see all of it or none
======================  =====================================================================

Imports the standard library only; every layer may use it.
"""
