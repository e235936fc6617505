"""Demo data: the paper's section-4 example and the bundled Merton pair. No Qt."""
