"""The std140 declarations of renderer/blocks.py: their offsets against hand-computed ones,
and, rendering for real, that a shader compiled through the registry with the generated includes
reads every field where the numpy packer wrote it.

The probe gives every scalar of a block a distinct value, by field name through the block's
dtype, and draws one pixel per scalar, each reading its member by GLSL name into a float target.
A wrong offset, stride or member order on either side shows as a wrong value at that pixel.
"""
from __future__ import annotations

from itertools import count

import moderngl
import numpy as np
import pytest

from renderer.blocks import (INCLUDES, LIGHT_BLOCK, SH_BLOCK, SH_RADIANCE_BLOCK, SHADOW_BLOCK, Block, Field,
                                Struct, length)
from renderer.gl.registry import LINE_BASE, ShaderRegistry, assemble
from renderer.limits import MAX_LIGHTS, MAX_SH_ORDER, MAX_SHADOW_TILES


def offsets(dtype: np.dtype) -> dict[str, int]:
    return {name: dtype.fields[name][1] for name in dtype.names}


# -- std140 rules, against hand-computed offsets -------------------------------------------------

def test_a_vec3_and_a_float_share_one_16_byte_slot():
    dtype = Block("B", (Field("a", "vec3"), Field("b", "float"), Field("c", "vec3"))).dtype()
    assert offsets(dtype) == {"a": 0, "b": 12, "c": 16}
    assert dtype.itemsize == 32


def test_scalars_and_vec2_align_to_their_size_and_the_block_rounds_up_to_16():
    dtype = Block("B", (Field("a", "float"), Field("b", "vec2"), Field("c", "int"), Field("d", "uint"),
                        Field("e", "ivec4"))).dtype()
    assert offsets(dtype) == {"a": 0, "b": 8, "c": 16, "d": 20, "e": 32}
    assert dtype.itemsize == 48
    assert Block("B", (Field("a", "float"),)).dtype().itemsize == 16


def test_arrays_of_float_and_vec3_have_a_16_byte_stride():
    dtype = Block("B", (Field("a", "float", 3), Field("b", "float"), Field("c", "vec3", 2))).dtype()
    assert offsets(dtype) == {"a": 0, "b": 48, "c": 64}
    assert dtype["a"].shape == (3,) and dtype["a"].base.itemsize == 16
    assert dtype["c"].base.itemsize == 16 and dtype.itemsize == 96


def test_a_mat4_is_64_bytes_aligned_to_16():
    dtype = Block("B", (Field("a", "float"), Field("m", "mat4"), Field("b", "float"))).dtype()
    assert offsets(dtype) == {"a": 0, "m": 16, "b": 80}
    assert dtype["m"].itemsize == 64 and dtype.itemsize == 96


def test_structs_align_to_16_and_round_their_size_up():
    inner = Struct("Inner", (Field("v", "vec3"),))
    dtype = Block("B", (Field("a", "float"), Field("s", inner), Field("b", "float"), Field("t", inner, 2))).dtype()
    assert offsets(dtype) == {"a": 0, "s": 16, "b": 32, "t": 48}
    assert dtype["s"].itemsize == 16 and dtype["t"].base.itemsize == 16 and dtype.itemsize == 80


def test_the_shipped_blocks_layouts():
    light = LIGHT_BLOCK.dtype(MAX_LIGHTS=MAX_LIGHTS)
    assert offsets(light) == {"light_count": 0, "lights": 16}
    record = light["lights"].base
    assert [record.fields[n][1] for n in record.names] == [0, 16, 32, 48, 64, 80, 96, 112, 128, 144] and record.itemsize == 160
    assert light.itemsize == 16 + (MAX_LIGHTS + 1) * 160
    tile = SHADOW_BLOCK.dtype(MAX_SHADOW_TILES=MAX_SHADOW_TILES)["tiles"].base
    assert offsets(tile) == {"view_projection": 0, "rect": 64, "filter_params": 80, "projection": 96, "soft": 112,
                             "contact": 128}
    assert tile.itemsize == 144
    assert SH_BLOCK.dtype(SH_ORDER=2).itemsize == 9 * 16 and SH_RADIANCE_BLOCK.dtype().itemsize == 9 * 16


def test_array_lengths_are_glsl_expressions_of_defines():
    assert length("(SH_ORDER + 1) * (SH_ORDER + 1)", {"SH_ORDER": 3}) == 16
    assert length("MAX_LIGHTS + 1", {"MAX_LIGHTS": 8}) == 9 and length(4, {}) == 4
    with pytest.raises(KeyError, match="MAX_LIGHTS"):
        length("MAX_LIGHTS + 1", {})
    with pytest.raises(ValueError, match="only defines"):
        length("MAX_LIGHTS / 2", {"MAX_LIGHTS": 8})


def test_each_struct_is_declared_once_before_its_block():
    text = LIGHT_BLOCK.glsl()
    assert text.count("struct Light {") == 1
    assert text.index("struct Light {") < text.index("layout(std140) uniform LightBlock {")
    assert "Light lights[MAX_LIGHTS + 1];" in text


def test_the_generated_include_keeps_line_numbers_of_the_file_around_it(tmp_path):
    (tmp_path / "probe.frag").write_text('// one\n#include "generated/SHRadianceBlock.glsl"\nnot glsl;\n')
    source = assemble(tmp_path / "probe.frag", {}, tmp_path)
    lines = source.text.splitlines()
    assert lines[lines.index("not glsl;") - 1] == "#line 3"  # back in file 0 at its line 3
    assert "generated/SHRadianceBlock.glsl" in str(source.files[1])
    assert f"#line {LINE_BASE + 1}" in lines  # the included file's lines: from file 1's base


# -- the probe: what GLSL reads where numpy wrote -------------------------------------------------

# A block of the tricky cases, compiled from its own text (it is not one of the shaders' includes).
PROBE_BLOCK = Block("ProbeBlock", (
    Field("p_vec3", "vec3"), Field("p_float", "float"), Field("p_floats", "float", 3), Field("p_vec2", "vec2"),
    Field("p_int", "int"), Field("p_uint", "uint"), Field("p_matrix", "mat4"), Field("p_vec3s", "vec3", 2),
    Field("p_inner", Struct("ProbeInner", (Field("q_float", "float"), Field("q_vec3", "vec3"))), 2),
))
SIZES = {"MAX_LIGHTS": MAX_LIGHTS, "MAX_SHADOW_TILES": MAX_SHADOW_TILES, "SH_ORDER": MAX_SH_ORDER}
BLOCKS = [LIGHT_BLOCK, SHADOW_BLOCK, SH_BLOCK, SH_RADIANCE_BLOCK, PROBE_BLOCK]
CHUNK = 48  # cases per probe program


def scalars(fields: tuple[Field, ...], dtype: np.dtype, glsl: str = "", path: tuple = ()):
    """(GLSL expression, index path into the packed array, numpy kind) of each scalar the probe reads.
    Of an array it reads the first two elements (a stride error shows at the second) and the last
    (an error in the length or the size before it shows there)."""
    for f in fields:
        sub = dtype[f.name]
        if f.count is None:
            yield from _element(f, sub, f"{glsl}{f.name}", path + (f.name,))
            continue
        n = sub.shape[0]
        for i in sorted({0, 1, n - 1} & set(range(n))):
            element = sub.base
            padded = element.names == ("value",)  # a float or vec2/vec3 padded to its 16-byte stride
            yield from _element(f, element["value"] if padded else element, f"{glsl}{f.name}[{i}]",
                                path + (f.name, i) + (("value",) if padded else ()))


def _element(f: Field, dtype: np.dtype, glsl: str, path: tuple):
    if isinstance(f.type, Struct):
        yield from scalars(f.type.fields, dtype, f"{glsl}.", path)
    elif f.type == "mat4":
        yield from ((f"{glsl}[{c}][{r}]", path + (c, r), "f") for c in range(4) for r in range(4))
    elif dtype.shape:
        yield from ((f"{glsl}[{c}]", path + (c,), dtype.base.kind) for c in range(dtype.shape[0]))
    else:
        yield glsl, path, dtype.kind


def fill(block: Block, values: count) -> tuple[np.ndarray, list[str], list[float]]:
    """The block packed by field name with a distinct value in each scalar the probe reads."""
    data = block.zeros(**SIZES)
    reads, expected = [], []
    for glsl, path, kind in scalars(block.fields, data.dtype):
        value = next(values)
        target = data
        for key in path[:-1]:
            target = target[key]
        target[path[-1]] = value if kind in "iu" else value + 0.375  # ints as ints, floats off the integers
        reads.append(glsl if kind == "f" else f"float({glsl})")
        expected.append(float(np.float32(value if kind in "iu" else value + 0.375)))
    return data, reads, expected


VERTEX = """void main() {  // one triangle over the whole target
    gl_Position = vec4(float((gl_VertexID & 1) * 4 - 1), float((gl_VertexID >> 1) * 4 - 1), 0.0, 1.0);
}
"""


def test_every_field_reads_back_as_packed(gl_ctx, tmp_path):
    values = count(1)
    filled = [fill(block, values) for block in BLOCKS]
    reads = [r for _, block_reads, _ in filled for r in block_reads]
    expected = np.array([e for _, _, block_expected in filled for e in block_expected], dtype=np.float32)
    # Pixel k reads scalar k. One program per CHUNK pixels: llvmpipe mis-runs a switch of about 80
    # cases reading uniform blocks, so each chunk's cases are compiled in one variant of their own.
    chunks = range(0, len(reads), CHUNK)
    cases = "".join(f"#if PROBE_CHUNK == {start}\n" + "".join(
        f"        case {k}: value = {reads[k]}; break;\n" for k in range(start, min(start + CHUNK, len(reads))))
        + "#endif\n" for start in chunks)
    includes = "".join(f'#include "{name}"\n' for name in INCLUDES)
    (tmp_path / "probe.vert").write_text(VERTEX)
    (tmp_path / "probe.frag").write_text(
        f"{includes}{PROBE_BLOCK.glsl()}\nlayout(location = 0) out float out_value;\n"
        f"void main() {{\n    float value = -1.0;\n    switch (int(gl_FragCoord.x)) {{\n{cases}    }}\n"
        "    out_value = value;\n}\n")
    registry = ShaderRegistry(gl_ctx, tmp_path)
    buffers = [gl_ctx.buffer(data.tobytes()) for data, _, _ in filled]
    target = gl_ctx.texture((len(reads), 1), 1, dtype="f4")
    fbo = gl_ctx.framebuffer(color_attachments=[target])
    vaos = []
    try:
        fbo.use()
        fbo.clear(-2.0)
        for start in chunks:
            program = registry.program("probe", {**SIZES, "PROBE_CHUNK": start})
            for binding, (block, buffer) in enumerate(zip(BLOCKS, buffers)):
                program[block.name].binding = binding
                buffer.bind_to_uniform_block(binding)
            vaos.append(gl_ctx.vertex_array(program, []))
            fbo.viewport = (start, 0, min(CHUNK, len(reads) - start), 1)
            vaos[-1].render(moderngl.TRIANGLES, vertices=3)
        got = np.frombuffer(fbo.read(viewport=(0, 0, len(reads), 1), components=1, dtype="f4"), dtype=np.float32)
    finally:
        for obj in [*vaos, fbo, target, *buffers]:
            obj.release()
    wrong = [f"{reads[k]}: read {got[k]}, packed {expected[k]}" for k in np.flatnonzero(got != expected)]
    assert not wrong, "\n".join(wrong[:20])
    assert len(set(expected.tolist())) == len(expected)  # each value distinct: a swapped pair cannot pass
