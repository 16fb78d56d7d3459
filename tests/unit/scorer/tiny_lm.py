"""A tiny, randomly initialised GPT-2 and a tiny byte-level BPE tokenizer, built and saved by tests.

No download: the tokenizer is trained on a few sentences, the weights are random.
"""

from __future__ import annotations

from pathlib import Path

CORPUS = [
    "A room containing bed, lamp, and chair.",
    "A room containing sink, towel, toilet, and tv.",
    "A room containing couch, tv, potted plant, and bed.",
    "A room containing oven, refrigerator, microwave, dining table, and chair.",
    "A room containing nightstand and wardrobe.",
]


def build_tiny_gpt2(folder: Path, seed: int = 0) -> Path:
    import torch
    from tokenizers import ByteLevelBPETokenizer
    from transformers import GPT2Config, GPT2LMHeadModel, PreTrainedTokenizerFast

    bpe = ByteLevelBPETokenizer()
    bpe.train_from_iterator(CORPUS * 4, vocab_size=300, min_frequency=1, special_tokens=["<|endoftext|>"])
    tokenizer = PreTrainedTokenizerFast(
        tokenizer_object=bpe._tokenizer, eos_token="<|endoftext|>", bos_token="<|endoftext|>"
    )
    torch.manual_seed(seed)
    config = GPT2Config(
        vocab_size=len(tokenizer),
        n_positions=128,
        n_embd=32,
        n_layer=2,
        n_head=2,
        bos_token_id=tokenizer.eos_token_id,
        eos_token_id=tokenizer.eos_token_id,
    )
    model = GPT2LMHeadModel(config)
    # Random weights give near-uniform predictions; sharpen them so label scores differ.
    with torch.no_grad():
        model.transformer.wte.weight.mul_(20.0)
    folder.mkdir(parents=True, exist_ok=True)
    model.save_pretrained(folder)
    tokenizer.save_pretrained(folder)
    return folder
