"""Everything that reads or writes the disk: case files, NetCDF/CSV writers, checkpoints."""
