"""interseg_cli.learning"""
