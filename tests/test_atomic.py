"""breakups.atomic: atomic writes, and figures in the format their path's suffix names."""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402

from breakups.atomic import atomic_path, figure_format, save_figure  # noqa: E402

PNG = b"\x89PNG\r\n\x1a\n"


def _figure():
    fig, ax = plt.subplots(figsize=(2, 2))
    ax.plot([0, 1], [0, 1])
    return fig


@pytest.mark.parametrize("name, magic", [("f.png", PNG), ("f.PNG", PNG), ("f", PNG), ("f.pdf", b"%PDF"),
                                         ("f.svg", b"<?xml")])
def test_save_figure_format_from_suffix(tmp_path, name, magic):
    fig = _figure()
    out = save_figure(fig, tmp_path / "sub" / name, dpi=50)
    assert out == tmp_path / "sub" / name
    assert out.read_bytes()[:len(magic)] == magic
    if name.endswith(".svg"):
        assert b"<svg" in out.read_bytes()[:2000]
    assert not plt.fignum_exists(fig.number)  # closed
    assert [p.name for p in out.parent.iterdir()] == [name]  # no temporary file left


def test_save_figure_keeps_figure_open_when_asked(tmp_path):
    fig = _figure()
    save_figure(fig, tmp_path / "f.png", close=False)
    assert plt.fignum_exists(fig.number)
    plt.close(fig)


def test_unknown_suffix_raises_and_writes_nothing(tmp_path):
    fig = _figure()
    with pytest.raises(ValueError, match=r"f\.jpg.*\.png, \.pdf, \.svg"):
        save_figure(fig, tmp_path / "f.jpg")
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ValueError, match="unknown suffix '.eps'"):
        figure_format("x/f.eps")
    assert figure_format("f.Pdf") == "pdf" and figure_format("f") == "png"


def test_failing_savefig_leaves_no_file_and_no_temp(tmp_path):
    fig = _figure()

    def boom(*args, **kwargs):
        with open(args[0], "wb") as fh:  # half a file, then the crash
            fh.write(PNG[:4])
        raise RuntimeError("disk on fire")

    fig.savefig = boom
    with pytest.raises(RuntimeError, match="disk on fire"):
        save_figure(fig, tmp_path / "f.pdf")
    assert list(tmp_path.iterdir()) == []
    assert not plt.fignum_exists(fig.number)  # closed even so


def test_failing_savefig_keeps_the_old_file(tmp_path):
    target = tmp_path / "f.png"
    save_figure(_figure(), target)
    old = target.read_bytes()
    fig = _figure()
    fig.savefig = lambda *a, **k: (_ for _ in ()).throw(RuntimeError("crash"))
    with pytest.raises(RuntimeError):
        save_figure(fig, target)
    assert target.read_bytes() == old and [p.name for p in tmp_path.iterdir()] == ["f.png"]


def test_atomic_path_failure_cleans_up(tmp_path):
    with pytest.raises(KeyError):
        with atomic_path(tmp_path / "a.txt") as tmp:
            tmp.write_text("half")
            raise KeyError("x")
    assert list(tmp_path.iterdir()) == []
