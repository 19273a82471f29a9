"""interseg_cli.features"""
