"""Writers of the fabrication products: STL, 3MF, STEP, BOM (see fabkit.export.run)."""
