"""The compiled batch regressor's source; see :mod:`arsmc.native`."""
