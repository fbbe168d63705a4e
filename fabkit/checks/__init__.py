"""manifold3d checks of fabricated assemblies (see fabkit.checks.solids and .run)."""
