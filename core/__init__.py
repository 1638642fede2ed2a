"""VisemeLab core: GUI-free data model, algorithms, storage and I/O. Never imports Qt."""
