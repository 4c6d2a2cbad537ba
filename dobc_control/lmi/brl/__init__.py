"""lmi/brl"""
