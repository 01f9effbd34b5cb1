"""The visual memory (section 1.3): images, features, retrieval index, topological graph, paths."""
