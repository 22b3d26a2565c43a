"""The shipped checkpoints' model cards have the shape users know from model hubs, and state the known limits."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
CARDS = sorted(ROOT.glob("checkpoints/*/README.md"))
SECTIONS = (
    "## Intended use",
    "## Training data",
    "## Training procedure",
    "## Evaluation",
    "## Limitations",
    "## License",
)


def test_every_shipped_checkpoint_has_a_card() -> None:
    assert {p.parent.name for p in CARDS} == {"xr1-sim-base", "xr1-sim-base-nouvmc", "xr1-sim-codes"}


@pytest.mark.parametrize("card", CARDS, ids=lambda p: p.parent.name)
def test_a_card_has_metadata_sections_and_a_generated_evaluation(card: Path) -> None:
    text = card.read_text()
    assert text.startswith("---\nlicense: apache-2.0\n"), "hub metadata (YAML front matter) first"
    positions = [text.find(s) for s in SECTIONS]
    assert -1 not in positions and positions == sorted(positions), "sections in the usual order"
    evaluation = text[text.find("## Evaluation") : text.find("## Limitations")]
    assert "<!-- records:begin " in evaluation and "](../../records/" in evaluation


@pytest.mark.parametrize("name", ["xr1-sim-base", "xr1-sim-codes"])
def test_the_cards_state_how_little_the_vision_codes_depend_on_the_image(name: str) -> None:
    text = " ".join((ROOT / "checkpoints" / name / "README.md").read_text().split())
    assert "1-3 of" in text and "128 entries" in text and "7 of the 13 positions" in text and "351" in text
