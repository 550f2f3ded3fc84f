"""Co-simulation of the drivetrain: the master (:mod:`.master`), the SSP file
(:mod:`.drivetrain`), the run-up run (:mod:`.couple`) and its analysis (:mod:`.runup`)."""
