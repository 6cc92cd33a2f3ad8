"""Datasets and LightningDataModules over data_prep shards, and the dataset contract that
data_prep writes to (manifest, schema, seeding): data_prep imports vsigd.data, never the reverse."""
