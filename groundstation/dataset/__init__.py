"""Helipad datasets in YOLO format: the synthetic generator and the HelipadCat importer."""
