"""Training data: the HDF5 sequence files, RadarSegDataset, data modules, sources, label generation."""
