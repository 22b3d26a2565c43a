"""xr1: the XR-1 vision-language-action method as one command-line program."""

__version__ = "0.2.0"
