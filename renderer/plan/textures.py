"""The texture-memory plan: every distinct image the scene's materials read (by content), its size
on the GPU and the texture-memory budget it must fit. Pure (file headers only, no pixels, no GL):
the planner reports it (``luces inspect``, ``luces validate``) and the texture cache
(renderer/gl/textures.py) uploads each image at the size decided here.

An image's GPU bytes: its tiles (a UDIM image is one atlas of equal tiles) at 4 bytes a texel
(raw 8-bit, kept as it is) or 8 (sRGB, 16-bit and float: decoded to half float), times 4/3 for
the mip chain. Over the budget, the largest image is halved (with a warning naming its file) until the
images fit or every one is down to MIN_SIDE.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from ..scene import Scene
from ..scene.model import TextureImage

DEFAULT_TEXTURE_BUDGET_BYTES = 1 << 30  # 1 GiB
MIN_SIDE = 8  # no image is downsampled below this many texels a side


def texel_bytes(image: TextureImage) -> int:
    """RGBA8 for raw 8-bit images, half-float RGBA for the rest (renderer/gl/textures.py says why)."""
    return 4 if image.eight_bit and not image.srgb else 8


def image_bytes(image: TextureImage, level: int) -> int:
    """GPU bytes of ``image`` halved ``level`` times, its mip chain included."""
    (w, h), (cols, rows) = downsampled(image, level), image.udim_grid
    return (w * cols * h * rows * texel_bytes(image) * 4) // 3


def downsampled(image: TextureImage, level: int) -> tuple[int, int]:
    """Each tile's size after halving ``level`` times (never below 1 texel)."""
    w, h = image.tile_size
    return max(w >> level, 1), max(h >> level, 1)


@dataclass
class TexturePlan:
    levels: dict[str, int] = field(default_factory=dict)  # image digest -> times halved
    images: dict[str, TextureImage] = field(default_factory=dict)  # image digest -> image
    warnings: list[str] = field(default_factory=list)

    @property
    def bytes(self) -> int:
        return sum(image_bytes(self.images[d], n) for d, n in self.levels.items())


def scene_images(scene: Scene) -> dict[str, TextureImage]:
    """Every distinct image (by content digest) the scene's materials read."""
    return {t.image.digest: t.image for m in scene.materials for t in m.textures.values()}


def plan_textures(scene: Scene, budget_bytes: int = DEFAULT_TEXTURE_BUDGET_BYTES) -> TexturePlan:
    """Each image's downsampling level so that all of them fit ``budget_bytes``."""
    images = scene_images(scene)
    plan = TexturePlan(levels={d: 0 for d in images}, images=images)
    while plan.bytes > budget_bytes:
        shrinkable = [d for d in images if min(downsampled(images[d], plan.levels[d])) > MIN_SIDE]
        if not shrinkable:
            break
        biggest = max(shrinkable, key=lambda d: image_bytes(images[d], plan.levels[d]))
        plan.levels[biggest] += 1
    for digest, level in plan.levels.items():
        if level:
            image = images[digest]
            (w, h), (nw, nh) = image.tile_size, downsampled(image, level)
            plan.warnings.append(f"texture {image.tiles[0][1]}: downsampled from {w}x{h} to {nw}x{nh} to fit the "
                                 f"{budget_bytes / (1 << 20):g} MiB texture budget")
    if plan.bytes > budget_bytes:
        plan.warnings.append(f"textures take {plan.bytes / (1 << 20):.1f} MiB even at {MIN_SIDE} texels a side, over "
                             f"the {budget_bytes / (1 << 20):g} MiB texture budget")
    return plan
