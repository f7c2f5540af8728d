"""The prompt files: one pair per task, versioned, hashed, documenting the real API and units."""

from __future__ import annotations

import hashlib
import shutil
from pathlib import Path

import pytest

from lgr2_ros import share
from lgr2_ros.language import translate
from lgr2_ros.language.api import APIS
from lgr2_ros.language.prompts import load_prompts
from lgr2_ros.world.tasks import LANGUAGE_TASKS as TASKS

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.parametrize("task", TASKS)
def test_prompt_pair_is_versioned_hashed_and_documents_the_api(task: str) -> None:
    p = load_prompts(task)
    files = [ROOT / "prompts" / task / f"{s}.txt" for s in ("motion_descriptor", "reward_coder")]
    want = hashlib.sha256(files[0].read_bytes() + b"\0" + files[1].read_bytes()).hexdigest()
    assert p.sha256 == f"sha256:{want}" and p.version == ("2" if task == "maze" else "1")
    assert "{instruction}" in p.motion_descriptor and "{description}" in p.reward_coder
    assert not p.motion_descriptor.startswith("#")  # metadata lines are not sent
    for fn in APIS[task].values():
        assert f"def {fn.signature}" in p.reward_coder
    text = p.motion_descriptor + p.reward_coder
    assert "cm." not in text.replace("centimetres", "") and "0.42 cm" not in text and "0.66 cm" not in text
    if task != "kitchen":
        assert "0.42" in text and "metres" in text
    filled = p.describe("  go there  ")
    assert "[Instruction]\ngo there\n" in filled


def test_editing_a_prompt_changes_the_hash_recorded_in_params(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    shutil.copytree(ROOT / "prompts", tmp_path / "prompts")
    monkeypatch.setenv("LGR2_SHARE_DIR", str(tmp_path))
    share.share_dir.cache_clear()
    try:
        before = translate("maze", "go to the bottom left room").prompt_hash
        path = tmp_path / "prompts" / "maze" / "reward_coder.txt"
        path.write_text(path.read_text() + "\nBe brief.\n")
        after = translate("maze", "go to the bottom left room").prompt_hash
        assert after == load_prompts("maze").sha256 and before != after
        (tmp_path / "prompts" / "maze" / "motion_descriptor.txt").write_text("no header\n{instruction}\n")
        with pytest.raises(ValueError, match="no '# version: N' header"):
            load_prompts("maze")
    finally:
        monkeypatch.delenv("LGR2_SHARE_DIR")
        share.share_dir.cache_clear()
