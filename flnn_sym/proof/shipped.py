"""SHA-256 of each proof entry shipped in ``flnn_sym/proof/proved/``.

Written by ``python tools/ship.py`` together with the entries; a shipped entry is
read only when its bytes have the digest listed here (:mod:`flnn_sym.proof.seal`).
"""

__all__ = ["DIGESTS"]

DIGESTS = {
    "eps-53fcfd8c519757d208ff7cef-4b962fd8484f.json":
        "55efd3defee9195e71211d94b6ff00aa910ac9d8ff8b52a36c0c82ca2ebb2179",
    "eps-53fcfd8c519757d208ff7cef-6967e49da754.json":
        "5d09f02c8c08db95bd558afe8036cc585b3c78a6c249d5f2741067d5f13df5e4",
    "eps-53fcfd8c519757d208ff7cef-b03a3fe5833f.json":
        "22182ae91f2eb66c566b54554e336659c6401ba7246acb29dfc771eab7abe4a6",
    "eps-f99115b9a0e9ce18a7302297-a46219473be7.json":
        "f41354cb4ca867c0fc014dc785791a42801b0f6fe924d781ccc56874b283febd",
    "sups-74ce2775e1e7ab7b5488419203251544.json":
        "6e850eb539f028917c2dce09ee8d991592113f1c90e97dd7f059f8f4d83a9eef",
    "sups-e25dc1089f61354582de3d780e93ebdb.json":
        "d73dabd9c55b08acf340954633556fb51f036567b7b4bb6888b3f41469afb50c",
}
"""Entry file name to the SHA-256 (hex) of its bytes."""
