"""qvs_nav: image-based robot navigation from an image memory (Remazeilles & Chaumette, 2007)."""

__version__ = "0.6.0"
