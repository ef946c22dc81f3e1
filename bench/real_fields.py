"""The real photometric-stereo captures (../shared/data/photometric-stereo, or $PS_DATA) as
linear reflectance fields, for the benchmarks that factorize them."""
import os

import numpy as np
from PIL import Image

ROOT = os.environ.get("PS_DATA", "../shared/data/photometric-stereo")


def images(obj, root=ROOT):
    """The 12 photographs, linearized from 8-bit sRGB: y x x x light x channel (float64)."""
    names = open(f"{root}/{obj}/images.txt").read().split()[1:]

    def linear(c):
        c = c / 255.0
        return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)

    return np.stack([linear(np.asarray(Image.open(f"{root}/{obj}/{n}").convert("RGB"), dtype=np.float64))
                     for n in names[:12]], axis=2)


def masked_field(obj, root=ROOT):
    """Pixels inside the object's mask x (12 lights x RGB), float32."""
    names = open(f"{root}/{obj}/images.txt").read().split()[1:]
    mask = np.asarray(Image.open(f"{root}/{obj}/{names[12]}").convert("L")) > 127
    return images(obj, root)[mask].reshape(int(mask.sum()), 36).astype(np.float32)
