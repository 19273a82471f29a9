"""The image the colour, texton and entropy blocks are computed on (paper Section VI: "an RGB
image from the Bumblebee 2 camera and a corresponding RGBD pointcloud from the Xtion").

A vertex is a set of Xtion pixels. :class:`ColourView` is one colour image with the map from such a
pixel set to its own pixels: the Xtion image itself (identity), or the Bumblebee2 image, where the
scene's object pixels are projected once per scene with
:func:`~interseg_cli.perception.pipeline.project_masks_to_camera` (z-buffered, so a pixel belongs
to the Xtion pixel whose 3-D point is nearest that camera) and any patch's pixels are a lookup.
"""

from __future__ import annotations

import numpy as np

from interseg_cli.features.color import rgb_to_hsv
from interseg_cli.features.textons import TextonCodebook
from interseg_cli.perception.types import ColourCamera, PerceivedScene

XTION = "xtion"


def texton_label_image(rgb: np.ndarray, objects: np.ndarray, codebook: TextonCodebook) -> np.ndarray:
    """(H*W,) int16 nearest codeword of every pixel in ``objects`` (H, W) bool, -1 elsewhere.

    Only the objects' bounding box (plus the filters' reach) is filtered, aligned to the pyramid
    so every object pixel sees exactly the neighbourhood the full image gives it."""
    h, w = objects.shape
    labels = np.full(h * w, -1, dtype=np.int16)
    if not objects.any():
        return labels
    bank = codebook.bank
    step = 2 ** max(0, bank.scales - 1)
    pad = (bank.ksize // 2 + 2) * step * 2
    a = 2 * step
    ys, xs = np.nonzero(objects)
    y0 = max(0, (int(ys.min()) - pad) // a * a)
    x0 = max(0, (int(xs.min()) - pad) // a * a)
    y1 = min(h, -(-(int(ys.max()) + 1 + pad) // a) * a)
    x1 = min(w, -(-(int(xs.max()) + 1 + pad) // a) * a)
    resp = bank.responses(rgb[y0:y1, x0:x1])
    sub = objects[y0:y1, x0:x1]
    labels.reshape(h, w)[y0:y1, x0:x1][sub] = codebook.assign(resp[sub])
    return labels


class ColourView:
    """One colour image of the scene, its HSV and texton maps (lazy), and where a patch of
    Xtion pixels lies in it (:meth:`pixels_of`).

    ``source_index`` (H'*W',) int64: the flat Xtion pixel each of this image's pixels shows (-1
    none); None for the Xtion image itself (the identity)."""

    def __init__(
        self,
        source: str,
        rgb: np.ndarray,
        objects: np.ndarray,
        codebook: TextonCodebook,
        source_index: np.ndarray | None = None,
        xtion_pixels: int = 0,
    ) -> None:
        self.source = source
        self.rgb = rgb
        self.h, self.w = rgb.shape[:2]
        self.rgb_flat = np.asarray(rgb).reshape(-1, 3)
        self.objects = objects
        self.codebook = codebook
        self._hsv: np.ndarray | None = None
        self._textons: np.ndarray | None = None  # labels so far (-1 = none yet) ...
        self._labelled = np.zeros(0, dtype=bool)  # ... and which pixels have one
        self._all_objects = False  # every object pixel labelled
        self._covered: np.ndarray | None = None  # this image's pixels that show an Xtion pixel
        self._shown = np.zeros(0, dtype=np.int64)  # ... and which one
        self._xtion_pixels = int(xtion_pixels)
        if source_index is not None:
            self._covered = np.flatnonzero(source_index >= 0)
            self._shown = source_index[self._covered]

    @property
    def hsv_flat(self) -> np.ndarray:
        """(H*W, 3) uint8 HSV."""
        if self._hsv is None:
            self._hsv = rgb_to_hsv(self.rgb).reshape(-1, 3)
        return self._hsv

    def hsv_at(self, pixels: np.ndarray) -> np.ndarray:
        """(M, 3) uint8 HSV of flat pixel indices ``pixels``: ``hsv_flat[pixels]``, converting
        only those pixels until the whole image has been (OpenCV converts pixel by pixel, so the
        values are the same)."""
        if self._hsv is not None:
            return self._hsv[pixels]
        px = np.asarray(pixels, dtype=np.int64)
        if len(px) == 0:
            return np.zeros((0, 3), dtype=np.uint8)
        return rgb_to_hsv(self.rgb_flat[px].reshape(-1, 1, 3)).reshape(-1, 3)

    @property
    def texton_labels(self) -> np.ndarray:
        """(H*W,) int16 nearest codeword per object pixel, -1 elsewhere (with any pixel
        :meth:`texton_labels_at` labelled outside the objects)."""
        if not self._all_objects:
            self.texton_labels_at(np.flatnonzero(np.asarray(self.objects).reshape(-1)))
            self._all_objects = True
        if self._textons is None:  # no object pixels
            self._textons = np.full(self.h * self.w, -1, dtype=np.int16)
            self._labelled = np.zeros(self.h * self.w, dtype=bool)
        return self._textons

    def texton_labels_at(self, pixels: np.ndarray) -> np.ndarray:
        """Codeword indices at flat pixel indices (pixels outside the objects are assigned too).

        Until the whole label image has been asked for, only the box of the pixels not labelled
        yet is filtered (:func:`texton_label_image` on their mask): the same labels, since every
        pixel sees the neighbourhood the full image gives it."""
        px = np.asarray(pixels, dtype=np.int64)
        if self._textons is None:
            self._textons = np.full(self.h * self.w, -1, dtype=np.int16)
            self._labelled = np.zeros(self.h * self.w, dtype=bool)
        todo = px[~self._labelled[px]]
        if len(todo):
            mask = np.zeros(self.h * self.w, dtype=bool)
            mask[todo] = True
            lab = texton_label_image(self.rgb, mask.reshape(self.h, self.w), self.codebook)
            self._textons[todo] = lab[todo]
            self._labelled[todo] = True
        return self._textons[px].astype(np.int64)

    def pixels_of(self, xtion_pixels: np.ndarray) -> np.ndarray:
        """(M',) flat indices of this image's pixels showing the Xtion pixels ``xtion_pixels``."""
        px = np.asarray(xtion_pixels, dtype=np.int64)
        if self._covered is None:
            return px
        member = np.zeros(self._xtion_pixels, dtype=bool)
        member[px] = True
        return self._covered[member[self._shown]]


def xtion_view(scene: PerceivedScene, codebook: TextonCodebook) -> ColourView:
    """The Xtion colour image of ``scene`` (patches map to themselves)."""
    return ColourView(XTION, scene.rgb, np.asarray(scene.cluster_labels) >= 0, codebook)


def projected_view(scene: PerceivedScene, camera: ColourCamera, codebook: TextonCodebook) -> ColourView:
    """``camera``'s image with every object pixel of ``scene`` projected into it."""
    from interseg_cli.perception.pipeline import project_masks_to_camera

    h, w = scene.rgb.shape[:2]
    index = np.where(
        np.asarray(scene.cluster_labels) >= 0, np.arange(h * w, dtype=np.int64).reshape(h, w), -1
    )
    shown = project_masks_to_camera(
        scene, camera.info, camera.base_T_camera, index, rectified=camera.rectified
    ).astype(np.int64)
    return ColourView(
        camera.name, camera.rgb, shown >= 0, codebook, source_index=shown.reshape(-1), xtion_pixels=h * w
    )
