"""Robot descriptions shipped with arsmc (installed as ``arsmc._robots``)."""
