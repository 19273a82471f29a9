"""Texton features (Section IV-A.2): Gabor filter bank -> k-means codebook -> histogram.

Leung-Malik style: every pixel gets a response vector from a bank of Gabor filters at
``orientations`` evenly spaced angles on ``scales`` Gaussian-pyramid levels (6 x 2 = 12 by
default), contrast-normalised as in Malik et al. (2001). A k-means codebook (k = 24) of response
vectors is fitted once on training frames and stored as a versioned JSON artifact (never pickle).
The feature is the normalised histogram of nearest-codeword assignments over the vertex patch.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from interseg_cli.features._patch import patch_pixels
from interseg_cli.features.errors import FeatureError

CODEBOOK_FORMAT = "interseg-texton-codebook"
CODEBOOK_VERSION = 1
DEFAULT_CODEBOOK = Path(__file__).resolve().parent.parent / "data" / "textons_default.json"
_CONTRAST = 0.03  # Malik et al.'s contrast-normalisation constant, for responses of a [0,1] image


@dataclass(frozen=True)
class GaborBank:
    """A bank of zero-mean, L1-normalised real Gabor kernels (cv2.getGaborKernel)."""

    orientations: int = 6
    scales: int = 2
    ksize: int = 11
    sigma: float = 2.0
    lambd: float = 5.0
    gamma: float = 0.5

    @property
    def dim(self) -> int:
        return self.orientations * self.scales

    def kernels(self) -> list[np.ndarray]:
        """``orientations`` (ksize, ksize) float32 kernels, angles k * pi / orientations."""
        out = []
        for i in range(self.orientations):
            theta = np.pi * i / self.orientations
            k = cv2.getGaborKernel(
                (self.ksize, self.ksize), self.sigma, theta, self.lambd, self.gamma, 0.0, ktype=cv2.CV_32F
            )
            k = k - k.mean()  # a flat region must respond 0
            out.append((k / np.abs(k).sum()).astype(np.float32))
        return out

    def responses(self, rgb: np.ndarray) -> np.ndarray:
        """(H, W, orientations * scales) float32 contrast-normalised responses of (H, W, 3) uint8.

        Level ``s`` filters the image downsampled ``s`` times by ``cv2.pyrDown`` and resizes the
        response back, so level 1 sees structure twice as coarse.
        """
        gray = cv2.cvtColor(np.ascontiguousarray(rgb, dtype=np.uint8), cv2.COLOR_RGB2GRAY)
        img = gray.astype(np.float32) / 255.0
        h, w = img.shape
        kernels = self.kernels()
        out = np.empty((h, w, self.dim), dtype=np.float32)
        level: np.ndarray = img
        for s in range(self.scales):
            if s > 0:
                level = cv2.pyrDown(level) if min(level.shape) >= 2 else level
            for i, k in enumerate(kernels):
                r = cv2.filter2D(level, cv2.CV_32F, k, borderType=cv2.BORDER_REFLECT)
                if r.shape != (h, w):
                    r = cv2.resize(r, (w, h), interpolation=cv2.INTER_LINEAR)
                out[:, :, s * self.orientations + i] = r
        return contrast_normalise(out)

    def to_dict(self) -> dict[str, Any]:
        return {
            "orientations": self.orientations,
            "scales": self.scales,
            "ksize": self.ksize,
            "sigma": self.sigma,
            "lambd": self.lambd,
            "gamma": self.gamma,
        }


def contrast_normalise(resp: np.ndarray) -> np.ndarray:
    """Scale each response vector r to ``r * log(1 + |r| / c) / |r|`` (Malik et al. 2001)."""
    norm = np.linalg.norm(resp, axis=-1, keepdims=True)
    scale = np.log1p(norm / _CONTRAST) / np.maximum(norm, 1e-12)
    return (resp * scale).astype(np.float32)


class TextonCodebook:
    """k codewords in Gabor-response space plus the bank that produced them."""

    def __init__(self, centers: np.ndarray, bank: GaborBank, *, fitted_on: str = "") -> None:
        c = np.asarray(centers, dtype=np.float32)
        if c.ndim != 2 or c.shape[1] != bank.dim or len(c) < 1:
            raise FeatureError(
                f"texton codebook: centers of shape {c.shape} do not match the bank's {bank.dim}-d responses"
            )
        self.centers = c
        self.bank = bank
        self.fitted_on = fitted_on
        self._c2 = (c.astype(np.float64) ** 2).sum(axis=1)

    @property
    def k(self) -> int:
        return len(self.centers)

    @property
    def id(self) -> str:
        """Stable 16-hex id: hash of the bank parameters and the codeword values."""
        h = hashlib.sha256(json.dumps(self.bank.to_dict(), sort_keys=True).encode())
        h.update(np.ascontiguousarray(self.centers, dtype="<f4").tobytes())
        return h.hexdigest()[:16]

    # -- fitting -------------------------------------------------------------------------------
    @classmethod
    def fit(
        cls,
        images: Sequence[np.ndarray],
        *,
        k: int = 24,
        seed: int = 0,
        masks: Sequence[np.ndarray | None] | None = None,
        bank: GaborBank | None = None,
        samples_per_image: int = 20000,
        fitted_on: str = "",
    ) -> TextonCodebook:
        """k-means (scikit-learn, seeded) on response vectors sampled from (H, W, 3) uint8 images.

        ``masks`` (H, W) bool restrict sampling (e.g. to object pixels). Deterministic per seed.
        """
        from sklearn.cluster import KMeans

        bank = bank or GaborBank()
        if not images:
            raise FeatureError("texton codebook: no training images given")
        if masks is not None and len(masks) != len(images):
            raise FeatureError(f"texton codebook: {len(masks)} masks for {len(images)} images")
        rng = np.random.default_rng(seed)
        samples = []
        for i, img in enumerate(images):
            resp = patch_pixels(bank.responses(img), None if masks is None else masks[i])
            if len(resp) > samples_per_image:
                resp = resp[np.sort(rng.choice(len(resp), samples_per_image, replace=False))]
            samples.append(resp)
        data = np.concatenate(samples).astype(np.float64)
        if len(data) < k:
            raise FeatureError(f"texton codebook: {len(data)} response samples for k={k} clusters")
        km = KMeans(n_clusters=k, n_init=4, random_state=int(rng.integers(2**31 - 1)))
        km.fit(data)
        # order codewords by norm so the artifact does not depend on k-means' label order
        centers = km.cluster_centers_[np.argsort(np.linalg.norm(km.cluster_centers_, axis=1))]
        return cls(centers, bank, fitted_on=fitted_on or f"{len(images)} image(s), seed {seed}")

    # -- use -----------------------------------------------------------------------------------
    def assign(self, responses: np.ndarray) -> np.ndarray:
        """(N,) int64 nearest-codeword index of (N, D) response vectors (squared Euclidean)."""
        r = np.asarray(responses, dtype=np.float32).reshape(-1, self.bank.dim)
        if len(r) == 0:
            return np.zeros(0, dtype=np.int64)
        d = self._c2[None, :] - 2.0 * (r @ self.centers.T).astype(np.float64)
        return np.argmin(d, axis=1)

    def histogram_of_labels(self, labels: np.ndarray) -> np.ndarray:
        """(k,) float32 normalised histogram of codeword indices (zeros if empty)."""
        if len(labels) == 0:
            return np.zeros(self.k, dtype=np.float32)
        counts = np.bincount(np.asarray(labels, dtype=np.int64), minlength=self.k)
        return (counts / counts.sum()).astype(np.float32)

    def histogram(self, patch_rgb: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
        """(k,) float32 texton histogram of the pixels ``mask`` (H, W) of an (H, W, 3) uint8 patch."""
        resp = self.bank.responses(patch_rgb)
        return self.histogram_of_labels(self.assign(patch_pixels(resp, mask)))

    # -- artifact ------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return {
            "format": CODEBOOK_FORMAT,
            "version": CODEBOOK_VERSION,
            "id": self.id,
            "k": self.k,
            "bank": self.bank.to_dict(),
            "fitted_on": self.fitted_on,
            "centers": self.centers.astype(np.float64).tolist(),  # float32 values, exact in JSON
        }

    def save(self, path: str | Path) -> Path:
        """Write the codebook as JSON (atomic rename); returns the path."""
        import os
        import tempfile

        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
        with os.fdopen(fd, "w") as fh:
            json.dump(self.to_dict(), fh, indent=1)
            fh.write("\n")
        os.chmod(tmp, 0o644)
        os.replace(tmp, p)
        return p

    @classmethod
    def load(cls, path: str | Path) -> TextonCodebook:
        """Read a codebook written by :meth:`save`; FeatureError naming the file otherwise."""
        p = Path(path)
        try:
            data = json.loads(p.read_text())
        except FileNotFoundError as err:
            raise FeatureError(f"{p}: texton codebook file does not exist") from err
        except (OSError, ValueError) as err:
            raise FeatureError(f"{p}: not a texton codebook (unreadable JSON: {err})") from err
        if not isinstance(data, dict) or data.get("format") != CODEBOOK_FORMAT:
            raise FeatureError(f"{p}: not a texton codebook (format is not {CODEBOOK_FORMAT!r})")
        if data.get("version") != CODEBOOK_VERSION:
            raise FeatureError(
                f"{p}: texton codebook version {data.get('version')!r} is not supported "
                f"(expected {CODEBOOK_VERSION})"
            )
        try:
            bank = GaborBank(**data["bank"])
            book = cls(
                np.asarray(data["centers"], dtype=np.float32), bank, fitted_on=str(data.get("fitted_on", ""))
            )
        except (KeyError, TypeError, ValueError) as err:
            raise FeatureError(f"{p}: texton codebook is malformed: {err}") from err
        bad = np.flatnonzero(~np.isfinite(book.centers).all(axis=tuple(range(1, book.centers.ndim))))
        if bad.size:
            raise FeatureError(f"{p}: texton codebook centre {int(bad[0])} is not finite")
        if int(data.get("k", book.k)) != book.k:
            raise FeatureError(f"{p}: texton codebook says k={data.get('k')} but has {book.k} centers")
        return book

    @classmethod
    def default(cls) -> TextonCodebook:
        """The codebook shipped in the package (interseg_cli/data/textons_default.json)."""
        return cls.load(DEFAULT_CODEBOOK)


def fit_from_image_files(
    paths: Sequence[str | Path], *, k: int = 24, seed: int = 0, bank: GaborBank | None = None
) -> TextonCodebook:
    """Fit a codebook on colour image files (PNG/JPEG, read with OpenCV); how the shipped
    default was made (the five frames of ../shared/real-rgbd, seed 0)."""
    images = []
    for p in paths:
        bgr = cv2.imread(str(p), cv2.IMREAD_COLOR)
        if bgr is None:
            raise FeatureError(f"{p}: cannot read as a colour image")
        images.append(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
    names = ", ".join(Path(p).parent.name + "/" + Path(p).name for p in paths)
    return TextonCodebook.fit(
        images, k=k, seed=seed, bank=bank, fitted_on=f"real RGB-D frames ({names}), seed {seed}"
    )
