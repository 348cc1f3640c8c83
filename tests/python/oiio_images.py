"""Reading images back with OpenImageIO's oiiotool (the venv has no OIIO bindings): size,
metadata and pixels of several images from one `oiiotool --info -v --dumpdata` run. The reader
is dlbatch's (batch/dlbatch/images.py), which dlbatch fit measures its renders with; the tests
use the same one."""

from dlbatch.images import Image, ImageReadError, iter_images, read_image, read_images

__all__ = ["Image", "ImageReadError", "iter_images", "read_image", "read_images"]
